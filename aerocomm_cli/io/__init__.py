"""Files: atomic writers, HDF5 and JSON results, result folders, schemas."""
