"""Data in and out: the canonical dataset format, units, measured recordings, input signals, noise, synthetic data.

Only the dataset format is imported here; the other modules (``measured``, ``importer``, ``rawfile``,
``timegrid``, ``starter``, ``inputs``, ``noise``, ``synthetic``, ``units``, ``regenerate``) are imported by
name so that reading a dataset does not pull in the models and the simulator.
"""

from .dataset import (FORMAT, Dataset, dataset_files, is_canonical, read_dataset, si_unit_names, validate_dataset,
                      write_dataset)

__all__ = ["FORMAT", "Dataset", "dataset_files", "is_canonical", "read_dataset", "si_unit_names",
           "validate_dataset", "write_dataset"]
