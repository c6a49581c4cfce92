# a filter module that does not exist: validate finds out too, not only run
extends: ../../scenarios/aided/check_gnss_outage.yaml
name: bad
filter: {type: "nomodule_xyz_insbench:Filt"}
