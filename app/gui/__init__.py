"""The artist tuning GUI: glfw + Dear ImGui (imgui-bundle) around the one rendering Pipeline.

Never imported by anything but the CLI (``aostudio gui``, ``aostudio`` with a display) and its
own tests. The modules, GUI-free ones first:

- :mod:`app.gui.param_ui`  the parameter table turned into widget specs (ranges, tooltips)
- :mod:`app.gui.document`  the edited parameters: undo/redo, dirty marker, preset path
- :mod:`app.gui.orbit`     orbit / pan / dolly / fly camera controller (numpy only)
- :mod:`app.gui.store`     the one adapter to :mod:`app.presets` (presets, engine export,
  workspace)
- :mod:`app.gui.renderer`  Pipelines at preview and full resolution, view textures, warm-up
- :mod:`app.gui.viewer`    the view area: grid / single + thumbnails, A/B wipe, pixel zoom
- :mod:`app.gui.panels`    the frame of windows; each section is a module of its own:
  :mod:`~app.gui.menus`, :mod:`~app.gui.parameters_panel`, :mod:`~app.gui.timings_panel`,
  :mod:`~app.gui.decomposition_panel`, :mod:`~app.gui.motion_panel`, :mod:`~app.gui.messages`
  (log, error banner), :mod:`~app.gui.views_panel` (toolbar, status), :mod:`~app.gui.dialogs`
  (confirmations, path dialogs, the panels' state), :mod:`~app.gui.style`
- :mod:`app.gui.session`   the document: scene, camera, parameters, the renderer, and the
  actions on them (open, load, save, export, workspace)
- :mod:`app.gui.live_analyses` the live reference, error decomposition and motion path,
  stepped with the frame on screen
- :mod:`app.gui.frame_stats` the window's frame rate, frame log and pass history
- :mod:`app.gui.studio`    the runner wiring (imgui-bundle + moderngl), ``--screenshot``
"""
