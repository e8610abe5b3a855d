# Owned by the model unit; see src/model/.
