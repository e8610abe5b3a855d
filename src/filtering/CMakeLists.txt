# Owned by the filtering unit; see src/filtering/.
