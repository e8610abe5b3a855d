# Owned by the geometry unit; see src/geometry/.
