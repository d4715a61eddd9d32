# Module 'server': see docs/architecture.md. Target icart::server is defined here once
# the module has sources (icart_add_library(server SOURCES ...)).
