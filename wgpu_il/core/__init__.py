"""What every part of the package uses: one voice for messages, checked numbers and call
arguments, limits checked before work, threads, projections, owned arrays."""
