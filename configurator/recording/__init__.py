"""The Rerun recording of every candidate and the viewer that opens it."""
