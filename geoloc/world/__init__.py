"""OSM -> World: semantic features with heights, the street graph, locations, areas."""
