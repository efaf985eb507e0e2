"""The map side of a location: the 2.5D city point cloud and the 2D map tiles."""
