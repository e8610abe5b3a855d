# Owned by the index unit; see src/index/.
