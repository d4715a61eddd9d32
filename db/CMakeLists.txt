# Module 'db': see docs/architecture.md. Target icart::db is defined here once
# the module has sources (icart_add_library(db SOURCES ...)).
