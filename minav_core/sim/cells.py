"""The characters of a map cell (maps.py, layouts.py): '#' wall, '.' free floor, 'o' obstacle."""

WALL, FREE, OBSTACLE = "#", ".", "o"
MAP_CHARS = frozenset(WALL + FREE + OBSTACLE)
