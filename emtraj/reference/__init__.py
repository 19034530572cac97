"""The fine-mesh reference: a direct optimal-control solution to measure plans against.

Mesh refinement over :class:`~emtraj.transcription.MeshTranscription` (:mod:`.refinement`) and
its starting points (:mod:`.warm_start`).
"""
