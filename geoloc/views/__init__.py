"""Ground views: street-level equirectangular panoramas rendered from the 2.5D world."""
