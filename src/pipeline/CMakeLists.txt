# Owned by the pipeline unit; see src/pipeline/.
