"""Template third-party tkc plugin: a descriptor, a solver and a sensor."""
