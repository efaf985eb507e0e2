# Any OpenStreetMap extract: .osm, .osm.bz2, .osm.gz or .osm.pbf (geoloc/world/load.py).
kind: osm
path: ???                  # the OSM file (required): geoloc-prepare world=osm world.path=<file>
city: null                 # null: from the file name (Helsinki.osm.pbf -> helsinki)
seed: 0                    # the default heights of untagged buildings, the routes

# --- shared with world=synthetic ---
location_spacing_m: 10.0   # metres between locations along the roads
level_height_m: 3.0        # metres per building:levels
default_levels_min: 1      # levels of a building without height tags: seeded per building in [min, max]
default_levels_max: 4
areas: auto                # auto: laid out over the extent | districts: the file's geoloc:district outlines
test_areas: [test_1, test_2, test_3]
test_locations: 500        # locations per test area (scaled down, with a warning, in a small city)
val_locations: 500
train_locations: null      # null: every location left for training
area_gap_m: 50.0           # no two areas closer than this
eval_share_max: 0.5        # validation + test take at most this share of the locations
routes_per_area: 500       # evaluation routes per test area
route_length: 40           # locations per route
