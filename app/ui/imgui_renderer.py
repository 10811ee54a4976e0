"""Dear ImGui on moderngl, for Dear ImGui 1.92's texture protocol (imgui-bundle >= 1.92).

Dear ImGui 1.92 no longer hands the backend one font atlas at start: with
``BackendFlags_.renderer_has_textures`` set, it lists textures in
``platform_io.textures`` each frame with a status (want_create / want_updates /
want_destroy) and the backend creates, patches and frees them; draw commands name their
texture with ``cmd.tex_ref.get_tex_id()``. moderngl-window 3.1.1's own integration predates
that protocol and fails, so this module is the project's renderer (imgui-bundle's
python_backends/opengl_base_backend.py, PyOpenGL, is the model it follows).

Texture ids are GL names (``texture.glo``). User images (debug views) are shown with
``ImguiRenderer.image(texture, size)``, which registers the texture for the current frame
only, so a texture a pass reallocated is never drawn from a stale name.

``WindowInput`` forwards moderngl-window events (mouse, keys, text, scroll) to ``imgui.io``.
"""
from __future__ import annotations

import ctypes

import moderngl
import numpy as np
from imgui_bundle import imgui

from app.gpu.programs import ShaderLibrary
from app.gpu.state import NEUTRAL, PREMULTIPLIED_UI_BLEND, Drawables, PipelineState
from app.gpu.uniforms import write_uniform

_INITIAL_VERTICES = 1 << 14
_VERTEX_FORMAT = ("2f 2f 4f1", "in_position", "in_uv", "in_color")
# Dear ImGui's own GL backend blend: colours are straight-alpha "over", and the target's alpha
# accumulates coverage (ONE, ONE_MINUS_SRC_ALPHA). The scissor rectangle changes per draw
# command, so it is set per command and cleared after, not declared.
UI_STATE = PipelineState(blend=PREMULTIPLIED_UI_BLEND)
_GL45_MIN_MAX_TEXTURE_SIZE = 16384


def orthographic_projection(pos, size) -> np.ndarray:
    """ImGui's display rectangle (y down) -> clip space, as GLSL column-major mat4 bytes."""
    l, t = pos
    r, b = pos[0] + size[0], pos[1] + size[1]
    return np.array([
        [2.0 / (r - l), 0.0, 0.0, 0.0],
        [0.0, 2.0 / (t - b), 0.0, 0.0],
        [0.0, 0.0, -1.0, 0.0],
        [(r + l) / (l - r), (t + b) / (b - t), 0.0, 1.0],
    ], np.float32)


class ImguiRenderer:
    """Draws ``imgui.get_draw_data()`` into a framebuffer; owns ImGui's textures and its buffers."""

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary):
        if not imgui.get_current_context():
            raise RuntimeError("ImguiRenderer needs an ImGui context: call imgui.create_context() first")
        self.ctx = ctx
        self.program = shaders.program("ui/imgui.vert", "ui/imgui.frag")
        self._textures: dict[int, moderngl.Texture] = {}  # ImGui's own (font atlas), by GL name
        self._frame_images: dict[int, moderngl.Texture] = {}  # user images drawn this frame
        self._vbo = ctx.buffer(reserve=_INITIAL_VERTICES * imgui.VERTEX_SIZE, dynamic=True)
        self._ibo = ctx.buffer(reserve=_INITIAL_VERTICES * 3 * imgui.INDEX_SIZE, dynamic=True)
        self.drawables = Drawables(ctx)
        io = imgui.get_io()
        io.backend_flags |= imgui.BackendFlags_.renderer_has_textures
        # OpenGL 4.5 guarantees 16384 texels a side. (Not ctx.info: it also queries framebuffer
        # state, which raises GL_INVALID_OPERATION while no framebuffer is complete.)
        pio = imgui.get_platform_io()
        pio.renderer_texture_max_width = pio.renderer_texture_max_height = _GL45_MIN_MAX_TEXTURE_SIZE

    # -- user images --------------------------------------------------------------------------
    def image(self, texture: moderngl.Texture, size, flip_y: bool = True) -> None:
        """imgui.image of a GL texture (bottom row first, as GL stores it, unless flip_y=False)."""
        self._frame_images[texture.glo] = texture
        uv0, uv1 = ((0, 1), (1, 0)) if flip_y else ((0, 0), (1, 1))
        imgui.image(imgui.ImTextureRef(texture.glo), imgui.ImVec2(*size), uv0=imgui.ImVec2(*uv0), uv1=imgui.ImVec2(*uv1))

    # -- the texture protocol -------------------------------------------------------------------
    def update_textures(self) -> None:
        for tex in imgui.get_platform_io().textures:
            if tex.status == imgui.ImTextureStatus.want_create:
                self._create(tex)
            elif tex.status == imgui.ImTextureStatus.want_updates:
                self._update(tex)
            elif tex.status == imgui.ImTextureStatus.want_destroy and tex.unused_frames > 0:
                # unused_frames > 0: no draw list of the frame being rendered still uses it.
                self._destroy(tex)

    def _create(self, tex) -> None:
        if tex.format != imgui.ImTextureFormat.rgba32:
            raise RuntimeError(f"ImGui asked for texture format {tex.format}; this renderer handles rgba32 only")
        pixels = np.asarray(tex.get_pixels_array(), np.uint8)
        texture = self.ctx.texture((tex.width, tex.height), 4, data=pixels.tobytes())
        # Bilinear: ImGui's baked anti-aliased lines need it.
        texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
        texture.repeat_x = texture.repeat_y = False
        self._textures[texture.glo] = texture
        tex.set_tex_id(texture.glo)
        tex.status = imgui.ImTextureStatus.ok

    def _update(self, tex) -> None:
        texture = self._textures[tex.tex_id]
        if texture.size != (tex.width, tex.height):
            raise RuntimeError(f"ImGui texture #{tex.unique_id} changed size without a re-create")
        pixels = np.asarray(tex.get_pixels_array(), np.uint8).reshape(tex.height, tex.width, 4)
        for r in tex.updates:
            block = np.ascontiguousarray(pixels[r.y:r.y + r.h, r.x:r.x + r.w])
            texture.write(block.tobytes(), viewport=(r.x, r.y, r.w, r.h))
        tex.status = imgui.ImTextureStatus.ok

    def _destroy(self, tex) -> None:
        texture = self._textures.pop(tex.tex_id, None)
        if texture is not None:
            texture.release()
        tex.set_tex_id(0)
        tex.status = imgui.ImTextureStatus.destroyed

    def _texture(self, tex_id: int) -> moderngl.Texture:
        texture = self._textures.get(tex_id) or self._frame_images.get(tex_id)
        if texture is None:
            raise RuntimeError(f"ImGui draw command uses texture {tex_id}, which is neither ImGui's nor "
                               "shown with ImguiRenderer.image() this frame")
        return texture

    # -- drawing --------------------------------------------------------------------------------
    def _vertex_array(self) -> moderngl.VertexArray:
        # Growing a buffer orphans it (new storage, same GL name), so the VAO stays valid;
        # Drawables rebuilds it on a program reload or if a buffer were ever another object.
        return self.drawables.vao(self.program, [(self._vbo, *_VERTEX_FORMAT)], index_buffer=self._ibo,
                                  index_element_size=imgui.INDEX_SIZE)

    def _fit(self, buffer: moderngl.Buffer, nbytes: int) -> None:
        if buffer.size < nbytes:
            buffer.orphan(max(nbytes, 2 * buffer.size))

    def render(self, draw_data, framebuffer: moderngl.Framebuffer) -> None:
        """Service the texture requests, then draw the lists into ``framebuffer`` (alpha-blended)."""
        self.update_textures()
        scale = draw_data.framebuffer_scale
        fb_w = int(draw_data.display_size.x * scale.x)
        fb_h = int(draw_data.display_size.y * scale.y)
        if fb_w <= 0 or fb_h <= 0:
            self._frame_images.clear()
            return
        ctx = self.ctx
        framebuffer.use()
        ctx.viewport = (0, 0, fb_w, fb_h)
        UI_STATE.apply(ctx)
        prog = self.program.program
        pos = (draw_data.display_pos.x, draw_data.display_pos.y)
        write_uniform(prog, "u_projection", orthographic_projection(pos, (draw_data.display_size.x, draw_data.display_size.y)))
        write_uniform(prog, "u_texture", 0)
        try:
            for cl in draw_data.cmd_lists:
                vtx_bytes = cl.vtx_buffer.size() * imgui.VERTEX_SIZE
                idx_bytes = cl.idx_buffer.size() * imgui.INDEX_SIZE
                if not vtx_bytes or not idx_bytes:
                    continue
                self._fit(self._vbo, vtx_bytes)
                self._fit(self._ibo, idx_bytes)
                self._vbo.write(ctypes.string_at(cl.vtx_buffer.data_address(), vtx_bytes))
                self._ibo.write(ctypes.string_at(cl.idx_buffer.data_address(), idx_bytes))
                vao = self._vertex_array()
                for cmd in cl.cmd_buffer:
                    if cmd.elem_count == 0:
                        continue
                    c = cmd.clip_rect
                    x0, y0 = (c.x - pos[0]) * scale.x, (c.y - pos[1]) * scale.y
                    x1, y1 = (c.z - pos[0]) * scale.x, (c.w - pos[1]) * scale.y
                    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, fb_w), min(y1, fb_h)
                    if x1 <= x0 or y1 <= y0:
                        continue
                    # GL's scissor origin is the bottom-left corner, ImGui's the top-left.
                    ctx.scissor = (int(x0), int(fb_h - y1), int(x1 - x0), int(y1 - y0))
                    self._texture(cmd.tex_ref.get_tex_id()).use(0)
                    # vtx_offset stays 0: the renderer does not set RendererHasVtxOffset.
                    vao.render(moderngl.TRIANGLES, vertices=cmd.elem_count, first=cmd.idx_offset)
        finally:
            ctx.scissor = None
            NEUTRAL.apply(ctx)
            self._frame_images.clear()

    def release(self) -> None:
        for tex in imgui.get_platform_io().textures:
            if tex.tex_id in self._textures:
                tex.set_tex_id(0)
                tex.status = imgui.ImTextureStatus.destroyed
        for texture in self._textures.values():
            texture.release()
        self._textures.clear()
        self.drawables.release()
        self._vbo.release()
        self._ibo.release()
        imgui.get_io().backend_flags &= ~imgui.BackendFlags_.renderer_has_textures


class WindowInput:
    """moderngl-window events -> imgui io. Each handler returns True when ImGui takes the event,
    so the window leaves it alone (no orbit while dragging a slider)."""

    _NAMED = {
        "TAB": "tab", "LEFT": "left_arrow", "RIGHT": "right_arrow", "UP": "up_arrow", "DOWN": "down_arrow",
        "PAGE_UP": "page_up", "PAGE_DOWN": "page_down", "HOME": "home", "END": "end", "INSERT": "insert",
        "DELETE": "delete", "BACKSPACE": "backspace", "SPACE": "space", "ENTER": "enter", "ESCAPE": "escape",
        "COMMA": "comma", "MINUS": "minus", "PERIOD": "period", "SLASH": "slash", "SEMICOLON": "semicolon",
        "EQUAL": "equal", "LEFT_BRACKET": "left_bracket", "RIGHT_BRACKET": "right_bracket",
        "BACKSLASH": "backslash", "CAPS_LOCK": "caps_lock", "LEFT_SHIFT": "left_shift",
        "RIGHT_SHIFT": "right_shift", "LEFT_CTRL": "left_ctrl", "RIGHT_CTRL": "right_ctrl",
        "LEFT_ALT": "left_alt", "RIGHT_ALT": "right_alt",
    }

    def __init__(self, wnd):
        self.wnd = wnd
        self.io = imgui.get_io()
        keys = wnd.keys
        names = dict(self._NAMED)
        names.update({c: c.lower() for c in "ABCDEFGHIJKLMNOPQRSTUVWXYZ"})
        names.update({f"NUMBER_{d}": f"_{d}" for d in range(10)})
        names.update({f"NUMPAD_{d}": f"keypad{d}" for d in range(10)})
        names.update({f"F{n}": f"f{n}" for n in range(1, 13)})
        self.keymap = {getattr(keys, k): getattr(imgui.Key, v) for k, v in names.items() if hasattr(keys, k)}
        self._buttons = {wnd.mouse.left: 0, wnd.mouse.right: 1, wnd.mouse.middle: 2}
        # The pointer's shape follows ImGui's (a resize arrow over the panel's edge). Dear ImGui
        # resizes a window from its edges only where the backend says it shows those shapes.
        self._native = getattr(wnd, "_window", None)  # pyglet's window; None headless
        self._cursor = None
        self.pointer = (-1.0, -1.0)  # the newest pointer position (UI coordinates); io.mouse_pos is last frame's
        if self._native is not None and hasattr(self._native, "get_system_mouse_cursor"):
            self.io.backend_flags |= imgui.BackendFlags_.has_mouse_cursors
        else:
            self._native = None

    _CURSORS = {"resize_ew": "CURSOR_SIZE_LEFT_RIGHT", "resize_ns": "CURSOR_SIZE_UP_DOWN",
                "resize_nwse": "CURSOR_SIZE_DOWN_RIGHT", "resize_nesw": "CURSOR_SIZE_DOWN_LEFT",
                "text_input": "CURSOR_TEXT", "hand": "CURSOR_HAND", "resize_all": "CURSOR_SIZE",
                "not_allowed": "CURSOR_NO"}

    def update_cursor(self) -> None:
        """Show ImGui's pointer shape for this frame (after imgui.render)."""
        if self._native is None:
            return
        want = imgui.get_mouse_cursor()
        if want == self._cursor:
            return
        self._cursor = want
        name = next((n for n in self._CURSORS if getattr(imgui.MouseCursor_, n, None) == want), None)
        kind = getattr(self._native, self._CURSORS[name], None) if name else None
        self._native.set_mouse_cursor(self._native.get_system_mouse_cursor(kind) if kind else None)

    def resize(self, width: int, height: int) -> None:
        w, h = self.wnd.size
        self.io.display_size = imgui.ImVec2(w, h)
        bw, bh = self.wnd.buffer_size
        self.io.display_framebuffer_scale = imgui.ImVec2(bw / w if w else 1.0, bh / h if h else 1.0)

    def key(self, key, action, modifiers) -> bool:
        io = self.io
        io.add_key_event(imgui.Key.mod_ctrl, bool(modifiers.ctrl))
        io.add_key_event(imgui.Key.mod_shift, bool(modifiers.shift))
        io.add_key_event(imgui.Key.mod_alt, bool(modifiers.alt))
        if key in self.keymap:
            io.add_key_event(self.keymap[key], action == self.wnd.keys.ACTION_PRESS)
        return io.want_capture_keyboard

    def text(self, char: str) -> bool:
        for c in char:
            self.io.add_input_character(ord(c))
        return self.io.want_text_input

    def mouse_position(self, x, y) -> bool:
        self.pointer = (float(x), float(y))
        self.io.add_mouse_pos_event(float(x), float(y))
        return self.io.want_capture_mouse

    def mouse_button(self, x, y, button, down: bool) -> bool:
        self.pointer = (float(x), float(y))
        self.io.add_mouse_pos_event(float(x), float(y))
        if button in self._buttons:
            self.io.add_mouse_button_event(self._buttons[button], down)
        return self.io.want_capture_mouse

    def scroll(self, dx: float, dy: float) -> bool:
        self.io.add_mouse_wheel_event(float(dx), float(dy))
        return self.io.want_capture_mouse
