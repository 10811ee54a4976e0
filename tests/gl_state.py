"""What the driver has bound, asked of the driver: the hazard checker's view of GL binding state.

tests/gl_hazards.py needs, at each dispatch and draw, the buffer at every storage-block and
uniform-block binding point, the texture and access at every image unit, the texture at every
texture unit, the attachments of the bound framebuffer and the buffers of a vertex array.
Asking GL (glGetIntegeri_v, glGetFramebufferAttachmentParameteriv ...) rather than mirroring
moderngl's bind calls means nothing is missed: moderngl's own rebinding (Texture.write binds
to the default texture unit), app/gpu/interface.py's cached block bindings, and the raw entry
points of app/gpu/glext.py (attach_layers re-points framebuffer attachments) all show. The
entry points come from the context's own loader, as app/gpu/glext.py and tests/gl_objects.py
get theirs. Queries that change state (the active texture unit, the bound vertex array) put
it back, so moderngl's state cache stays true.
"""
from __future__ import annotations

import ctypes

import moderngl

from gl_objects import gl_loader

_GET_I = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.c_uint, ctypes.POINTER(ctypes.c_int))
_GET = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.POINTER(ctypes.c_int))
_ONE = ctypes.CFUNCTYPE(None, ctypes.c_uint)
_GET_UNIFORM = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_int))
_GET_OBJECT = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.c_uint, ctypes.POINTER(ctypes.c_int))
_GET_LEVEL = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.c_int, ctypes.c_uint, ctypes.POINTER(ctypes.c_int))
_FB_ATTACHMENT = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.c_uint, ctypes.c_uint, ctypes.POINTER(ctypes.c_int))

GL_SHADER_STORAGE_BUFFER_BINDING = 0x90D3
GL_UNIFORM_BUFFER_BINDING = 0x8A28
GL_IMAGE_BINDING_NAME = 0x8F3A
GL_IMAGE_BINDING_ACCESS = 0x8F3E
GL_IMAGE_BINDING_FORMAT = 0x906E
GL_READ_ONLY, GL_WRITE_ONLY = 0x88B8, 0x88B9
GL_ACTIVE_TEXTURE, GL_TEXTURE0 = 0x84E0, 0x84C0
GL_VERTEX_ARRAY_BINDING = 0x85B5
GL_ELEMENT_ARRAY_BUFFER_BINDING = 0x8895
GL_VERTEX_ATTRIB_ARRAY_ENABLED = 0x8622
GL_VERTEX_ATTRIB_ARRAY_BUFFER_BINDING = 0x889F
GL_MAX_VERTEX_ATTRIBS = 0x8869
GL_DRAW_FRAMEBUFFER_BINDING = 0x8CA6
GL_MAX_COLOR_ATTACHMENTS = 0x8CDF
GL_COLOR_ATTACHMENT0, GL_DEPTH_ATTACHMENT, GL_STENCIL_ATTACHMENT = 0x8CE0, 0x8D00, 0x8D20
GL_FRAMEBUFFER_ATTACHMENT_OBJECT_TYPE, GL_FRAMEBUFFER_ATTACHMENT_OBJECT_NAME = 0x8CD0, 0x8CD1
GL_TEXTURE = 0x1702
GL_SAMPLER_BINDING, GL_TEXTURE_INTERNAL_FORMAT = 0x8919, 0x1003
GL_TEXTURE_MIN_FILTER, GL_TEXTURE_MAG_FILTER, GL_TEXTURE_COMPARE_MODE = 0x2801, 0x2800, 0x884C

# texture binding queries (GL_TEXTURE_BINDING_*) by target
BINDING_1D, BINDING_2D, BINDING_3D, BINDING_CUBE = 0x8068, 0x8069, 0x806A, 0x8514
BINDING_2D_ARRAY, BINDING_BUFFER, BINDING_2D_MS = 0x8C1D, 0x8C2C, 0x9104
# sampler uniform type -> the texture target it reads (GL 4.5 spec table 7.3)
SAMPLER_TARGETS = {
    0x8B5D: BINDING_1D, 0x8B5E: BINDING_2D, 0x8B5F: BINDING_3D, 0x8B60: BINDING_CUBE, 0x8B62: BINDING_2D,
    0x8DC1: BINDING_2D_ARRAY, 0x8DC4: BINDING_2D_ARRAY, 0x8DC5: BINDING_CUBE, 0x8DC2: BINDING_BUFFER,
    0x8DCA: BINDING_2D, 0x8DCB: BINDING_3D, 0x8DCC: BINDING_CUBE, 0x8DCF: BINDING_2D_ARRAY, 0x8DD0: BINDING_BUFFER,
    0x8DD2: BINDING_2D, 0x8DD3: BINDING_3D, 0x8DD4: BINDING_CUBE, 0x8DD7: BINDING_2D_ARRAY, 0x8DD8: BINDING_BUFFER,
    0x9108: BINDING_2D_MS, 0x9109: BINDING_2D_MS, 0x910A: BINDING_2D_MS,
}
IMAGE_TYPES = range(0x904C, 0x906D)  # GL_IMAGE_1D .. GL_UNSIGNED_INT_IMAGE_2D_MULTISAMPLE_ARRAY


class GlState:
    """Binding-state queries on one context (GL names; 0 = nothing bound)."""

    def __init__(self, ctx: moderngl.Context):
        fn = gl_loader(ctx)
        self._get_i = fn("glGetIntegeri_v", _GET_I)
        self._get = fn("glGetIntegerv", _GET)
        self._active_texture = fn("glActiveTexture", _ONE)
        self._bind_vao = fn("glBindVertexArray", _ONE)
        self._get_attrib = fn("glGetVertexAttribiv", _GET_I)
        self._get_uniform = fn("glGetUniformiv", _GET_UNIFORM)
        self._fb_attachment = fn("glGetNamedFramebufferAttachmentParameteriv", _FB_ATTACHMENT)
        self._texture_parameter = fn("glGetTextureParameteriv", _GET_OBJECT)
        self._texture_level_parameter = fn("glGetTextureLevelParameteriv", _GET_LEVEL)
        self._sampler_parameter = fn("glGetSamplerParameteriv", _GET_OBJECT)
        self.max_attribs = self.integer(GL_MAX_VERTEX_ATTRIBS)
        self.max_colors = self.integer(GL_MAX_COLOR_ATTACHMENTS)

    def integer(self, pname: int) -> int:
        v = ctypes.c_int(0)
        self._get(pname, ctypes.byref(v))
        return v.value

    def indexed(self, pname: int, index: int) -> int:
        v = ctypes.c_int(0)
        self._get_i(pname, index, ctypes.byref(v))
        return v.value

    def units(self, program: int, location: int, count: int) -> list[int]:
        """The texture or image units an (array of) sampler or image uniform(s) holds. Read
        here, not through moderngl's Uniform.value, which misreads image uniforms."""
        out = []
        v = ctypes.c_int(0)
        for i in range(count):
            self._get_uniform(program, location + i, ctypes.byref(v))
            out.append(v.value)
        return out

    def storage_buffer(self, binding: int) -> int:
        return self.indexed(GL_SHADER_STORAGE_BUFFER_BINDING, binding)

    def uniform_buffer(self, binding: int) -> int:
        return self.indexed(GL_UNIFORM_BUFFER_BINDING, binding)

    def image(self, unit: int) -> tuple[int, bool, bool]:
        """(texture, bound for reading, bound for writing) at image unit ``unit``."""
        access = self.indexed(GL_IMAGE_BINDING_ACCESS, unit)
        return self.indexed(GL_IMAGE_BINDING_NAME, unit), access != GL_WRITE_ONLY, access != GL_READ_ONLY

    def image_format(self, unit: int) -> int:
        """The internal format image unit ``unit`` is bound with (glBindImageTexture's format)."""
        return self.indexed(GL_IMAGE_BINDING_FORMAT, unit)

    def sampling(self, unit: int, tex: int) -> tuple[int, int, int, int]:
        """(internal format of level 0, min filter, mag filter, compare mode) with which texture
        unit ``unit`` samples ``tex``: the filters and compare mode of the sampler object bound
        there, if any, else the texture's."""
        v = ctypes.c_int(0)
        self._texture_level_parameter(tex, 0, GL_TEXTURE_INTERNAL_FORMAT, ctypes.byref(v))
        internal = v.value
        sampler = self.at_unit(unit, GL_SAMPLER_BINDING)
        get = (lambda p: self._sampler_parameter(sampler, p, ctypes.byref(v))) if sampler else \
            (lambda p: self._texture_parameter(tex, p, ctypes.byref(v)))
        params = []
        for pname in (GL_TEXTURE_MIN_FILTER, GL_TEXTURE_MAG_FILTER, GL_TEXTURE_COMPARE_MODE):
            get(pname)
            params.append(v.value)
        return (internal, *params)

    def texture(self, unit: int, binding_target: int) -> int:
        return self.at_unit(unit, binding_target)

    def at_unit(self, unit: int, pname: int) -> int:
        """A state of texture unit ``unit`` (a texture or sampler binding), the active unit put back."""
        before = self.integer(GL_ACTIVE_TEXTURE)
        self._active_texture(GL_TEXTURE0 + unit)
        try:
            return self.integer(pname)
        finally:
            self._active_texture(before)

    def vertex_buffers(self, vao: int) -> tuple[set, int]:
        """({buffer of each enabled attribute}, element buffer) of vertex array ``vao``."""
        before = self.integer(GL_VERTEX_ARRAY_BINDING)
        self._bind_vao(vao)
        try:
            buffers = set()
            v = ctypes.c_int(0)
            for i in range(self.max_attribs):
                self._get_attrib(i, GL_VERTEX_ATTRIB_ARRAY_ENABLED, ctypes.byref(v))
                if v.value:
                    self._get_attrib(i, GL_VERTEX_ATTRIB_ARRAY_BUFFER_BINDING, ctypes.byref(v))
                    if v.value:
                        buffers.add(v.value)
            return buffers, self.integer(GL_ELEMENT_ARRAY_BUFFER_BINDING)
        finally:
            self._bind_vao(before)

    def draw_framebuffer(self) -> int:
        return self.integer(GL_DRAW_FRAMEBUFFER_BINDING)

    def attachments(self, fbo: int) -> dict:
        """{attachment index (colour i, or -1 for depth/stencil): texture} of framebuffer ``fbo``
        (0, the default framebuffer, has none of ours; renderbuffers cannot be image-stored)."""
        if fbo == 0:
            return {}
        out = {}
        points = [(i, GL_COLOR_ATTACHMENT0 + i) for i in range(self.max_colors)]
        points += [(-1, GL_DEPTH_ATTACHMENT), (-1, GL_STENCIL_ATTACHMENT)]
        v = ctypes.c_int(0)
        for index, point in points:
            self._fb_attachment(fbo, point, GL_FRAMEBUFFER_ATTACHMENT_OBJECT_TYPE, ctypes.byref(v))
            if v.value == GL_TEXTURE:
                self._fb_attachment(fbo, point, GL_FRAMEBUFFER_ATTACHMENT_OBJECT_NAME, ctypes.byref(v))
                out.setdefault(index, set()).add(v.value)
        return out
