"""Deliberately simple numpy mirrors of the GPU passes, for tests and for readers."""
