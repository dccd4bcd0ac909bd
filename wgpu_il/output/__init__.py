"""Files out: images and buffers written whole or not at all, debug views, sequence
writers and `wgpu-il animate`."""
