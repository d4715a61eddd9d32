# libFuzzer targets (clang only; configure with -DICART_FUZZ=ON and
# CMAKE_CXX_COMPILER=clang++, see scripts/fuzz.sh). Each target links the
# module it exercises, built with the same fuzzer + ASan/UBSan flags.
foreach(t fuzz_frame_decoder fuzz_job_request)
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE icart::api)
  target_compile_options(${t} PRIVATE -fsanitize=fuzzer)
  target_link_options(${t} PRIVATE -fsanitize=fuzzer)
  icart_target_options(${t})
endforeach()
