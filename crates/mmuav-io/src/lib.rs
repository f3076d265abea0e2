//! The MMAUD dataset layer: sequence folders, npy point clouds, labels, query/truth/submission CSVs, atomic writes.
