# an output location on a file system where nothing can be created (even by root)
name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
navigation: {duration_h: 0.1}
outputs: {dir: /proc/insbench_corpus}
