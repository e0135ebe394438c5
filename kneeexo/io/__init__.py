"""Result files: atomic output, provenance, and the HDF5 result schema.

Imports nothing else from kneeexo, so every layer (optim, analysis, exo, record) may use it.
"""

from kneeexo.io.atomic import atomic_path, write_bytes_atomic, write_text_atomic
from kneeexo.io.hdf5 import (
    SCHEMA,
    SCHEMA_VERSION,
    ResultFileError,
    open_result,
    read_attrs,
    read_group_attrs,
    read_group_frame,
    write_result,
)
from kneeexo.io.provenance import canonical_json, collect_provenance, hash_model

__all__ = [
    "SCHEMA",
    "SCHEMA_VERSION",
    "ResultFileError",
    "atomic_path",
    "canonical_json",
    "collect_provenance",
    "hash_model",
    "open_result",
    "read_attrs",
    "read_group_attrs",
    "read_group_frame",
    "write_bytes_atomic",
    "write_result",
    "write_text_atomic",
]
