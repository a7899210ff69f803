"""OpenStreetMap environments: landmarks, Voronoi cell graph, geodesy, trajectory simulation, map
rendering."""
