# Owned by the build unit.
