"""HDRI backgrounds: reading equirectangular maps, their lighting summary, the library of a
folder (train / test split, corrupt files skipped), manifests of public HDRIs and fetching them."""
