# Module 'experiment' (being written).
