"""Pure math and utilities: units, physics, geometry, gain maps, capacity regions, water-filling."""
