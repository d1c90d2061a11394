"""DVC stage entrypoints: read params, call minav_core, write outputs."""
