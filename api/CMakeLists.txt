# Module 'api': see docs/architecture.md. Target icart::api is defined here once
# the module has sources (icart_add_library(api SOURCES ...)).
