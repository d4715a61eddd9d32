# Module 'sim' (being written).
