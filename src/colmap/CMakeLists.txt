# Owned by the colmap unit; see src/colmap/.
