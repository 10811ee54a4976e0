"""The window's user interface (imported only by app/window.py): the viewer that wires it
(viewer.py), camera input, the settings store with rollback, the panel layout, the blit, the
Dear ImGui renderer, the panels and widgets, and the debug views."""
