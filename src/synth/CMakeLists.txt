# Owned by the synth unit; see src/synth/.
