"""Render passes begun from a C descriptor built once and reused while the pass's attachments and
timestamps stay the same.

wgpu-py 0.32 builds a render pass's descriptor in Python at every `begin_render_pass`: each
attachment is checked, converted (string enums to ints) and copied into cffi structs, ~15 µs
each. Beginning and ending the RSM's pass (three colour targets and depth) took 86 µs on this
repository's lavapipe host, the G-buffer's (one target and depth) 49 µs, of which the native
call is a few µs; a frame begins three such passes (G-buffer, RSM, shadow map), a point light
six more. The descriptor is the same every frame (the same texture views, load ops and query
indices), and wgpu-native reads it only during the call, so a pass keeps the struct it built
(`RenderPassDescriptors`) and begins from it again: the G-buffer, RSM and shadow-map passes'
recording fell 120 / 115 / 52 → 33 / 30 / 23 µs (cornell 64×64, medians of 400 recordings).

The cache's key is the descriptor itself (the views and query set by identity: the key holds
them, so a view is never mistaken for a later one at the same address). A texture that is
reallocated gets a new view, hence a new entry; the cache starts over when it holds `limit`
entries. Where wgpu-py lacks the internals used here (another version than the pinned 0.32),
or with WGPU_IL_PLAIN_RENDER_PASSES=1, every pass is begun with the public begin_render_pass.
"""

from __future__ import annotations

import os

from ..frame.encoder import FrameEncoder

try:  # wgpu-py 0.32's own descriptor helpers (what begin_render_pass itself calls)
    from wgpu.backends.wgpu_native import _api as _native

    _CACHED = all(hasattr(_native, name) for name in (
        "ffi", "lib", "libf", "new_struct_p", "new_array", "to_c_string_view",
        "GPURenderPassEncoder", "GPUCommandEncoder")) and all(
        hasattr(_native.GPUCommandEncoder, name) for name in (
            "_create_render_pass_color_attachment", "_create_render_pass_stencil_attachment"))
except ImportError:  # pragma: no cover (another backend)
    _native, _CACHED = None, False

CACHED = _CACHED and os.environ.get("WGPU_IL_PLAIN_RENDER_PASSES", "") in ("", "0")


def _frozen(attachment: dict | None) -> tuple | None:
    """A descriptor part as a hashable key; the objects in it (views, query sets) by identity."""
    return None if attachment is None else tuple(attachment.items())


class RenderPassDescriptors:
    """One pass's render-pass descriptors (see the module docstring); `begin` takes the keywords
    of GPUCommandEncoder.begin_render_pass."""

    def __init__(self, limit: int = 64):
        #: entries kept at most: one per light view and descriptor (four point lights: 24)
        self.limit = limit
        self._structs: dict[tuple, object] = {}

    def __len__(self) -> int:
        """Descriptors held."""
        return len(self._structs)

    def begin(self, encoder, *, label: str = "", color_attachments,
              depth_stencil_attachment=None, timestamp_writes=None):
        """`encoder.begin_render_pass(...)` (`encoder`: a GPUCommandEncoder or a
        frame.encoder.FrameEncoder), from the struct built for the same descriptor before."""
        if not CACHED:
            return encoder.begin_render_pass(
                label=label, color_attachments=color_attachments,
                depth_stencil_attachment=depth_stencil_attachment,
                timestamp_writes=timestamp_writes)
        frame = isinstance(encoder, FrameEncoder)
        command_encoder = encoder.encoder if frame else encoder
        key = (label, tuple(_frozen(c) for c in color_attachments),
               _frozen(depth_stencil_attachment), _frozen(timestamp_writes))
        struct = self._structs.get(key)
        if struct is None:
            if len(self._structs) >= self.limit:
                self._structs.clear()  # views of reallocated textures, light views gone
            struct = self._structs[key] = _descriptor(
                command_encoder, label, color_attachments, depth_stencil_attachment,
                timestamp_writes)
        if frame:  # the shared compute pass ended first; logged while a replay records
            return encoder.begin_render_pass_from(struct, label, key)
        raw = _native.libf.wgpuCommandEncoderBeginRenderPass(command_encoder._internal, struct)
        return _native.GPURenderPassEncoder(label, raw, command_encoder._device)


def _descriptor(encoder, label, color_attachments, depth_stencil_attachment, timestamp_writes):
    """The WGPURenderPassDescriptor that wgpu-py 0.32's begin_render_pass builds (its code,
    with the same helpers; the structs it points to live as long as it does: new_struct_p)."""
    n = _native
    timestamps = n.ffi.NULL
    if timestamp_writes is not None:
        timestamps = n.new_struct_p(
            "WGPUPassTimestampWrites *", querySet=timestamp_writes["query_set"]._internal,
            beginningOfPassWriteIndex=timestamp_writes.get(
                "beginning_of_pass_write_index", n.lib.WGPU_QUERY_SET_INDEX_UNDEFINED),
            endOfPassWriteIndex=timestamp_writes.get(
                "end_of_pass_write_index", n.lib.WGPU_QUERY_SET_INDEX_UNDEFINED))
    colours = [encoder._create_render_pass_color_attachment(c) for c in color_attachments]
    depth = n.ffi.NULL
    if depth_stencil_attachment is not None:
        depth = encoder._create_render_pass_stencil_attachment(depth_stencil_attachment)
    return n.new_struct_p(
        "WGPURenderPassDescriptor *", label=n.to_c_string_view(label),
        colorAttachments=n.new_array("WGPURenderPassColorAttachment[]", colours),
        colorAttachmentCount=len(colours), depthStencilAttachment=depth,
        timestampWrites=timestamps, occlusionQuerySet=n.ffi.NULL)
