name: !!python/object/apply:os.system ['echo pwned']
site: {lat_deg: 36}
