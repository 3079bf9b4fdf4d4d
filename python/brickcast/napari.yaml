name: brickcast
display_name: brickcast
contributions:
  commands:
    - id: brickcast.get_reader
      python_name: brickcast._napari:napari_get_reader
      title: Open a brickcast store
    - id: brickcast.live_view
      python_name: brickcast._napari:BrickcastView
      title: brickcast's full-resolution 3-D view of napari's camera
  readers:
    - command: brickcast.get_reader
      filename_patterns: ["*.bcs", "*.BCS"]
      accepts_directories: false
  widgets:
    - command: brickcast.live_view
      display_name: brickcast 3-D view
