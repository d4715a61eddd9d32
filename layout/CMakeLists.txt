# Module 'layout': see docs/architecture.md. Target icart::layout is defined here once
# the module has sources (icart_add_library(layout SOURCES ...)).
