# Module 'planner': see docs/architecture.md. Target icart::planner is defined here once
# the module has sources (icart_add_library(planner SOURCES ...)).
