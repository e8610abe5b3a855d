# Owned by the matching unit; see src/matching/.
