name: brickcast
display_name: brickcast
contributions:
  commands:
    - id: brickcast.get_reader
      python_name: brickcast._napari:napari_get_reader
      title: Open a brickcast store
    - id: brickcast.render_view
      python_name: brickcast._napari:render_view
      title: Render the 3D view with brickcast
  readers:
    - command: brickcast.get_reader
      filename_patterns: ["*.bcs"]
      accepts_directories: false
  widgets:
    - command: brickcast.render_view
      display_name: brickcast render
      autogenerate: true
