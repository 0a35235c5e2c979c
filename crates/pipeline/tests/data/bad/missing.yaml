# A study with nothing but a name.
name: lonely
