"""One frame: its light plan, pass list, sizes, encoder, recording replayed while nothing
changes, the pipelined frame loop, counters, read-back and the Frame it returns."""
