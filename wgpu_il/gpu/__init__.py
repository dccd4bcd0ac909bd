"""The GPU side every pass builds on: the device, bindings declared by name, uniform layouts,
shaders, the per-frame uniform buffer, render-pass descriptors and the scene's buffers."""
