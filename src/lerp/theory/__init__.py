"""The theory lab: the paper's lemmas checked exactly on small tabular MDPs (``lerp theory``)."""
