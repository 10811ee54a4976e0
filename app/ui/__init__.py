"""The window's user interface: Dear ImGui renderer, panels, debug views (imported only by app/window.py)."""
