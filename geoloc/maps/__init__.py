"""The map side of a location: the 2.5D city point cloud and the 2D map tiles.

- ``features``: the World's features, checked against their category's kind;
- ``mesh``: one trimesh mesh per category (extruded buildings, flat areas, merged ribbons);
- ``point_cloud``: ``sample_city_cloud``, the meshes sampled by true area, one label per point;
- ``tile_style``: the carto-like look of a tile (``PALETTE``, widths, draw order) as Mapnik styles;
- ``tiles``: ``TileRenderer``, heading-up 256 x 256 RGBA tiles from Mapnik.
"""
