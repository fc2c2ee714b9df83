"""Splits of a dataset: Easy / Medium / Hard categories, seen / unseen instances, HDRIs."""
