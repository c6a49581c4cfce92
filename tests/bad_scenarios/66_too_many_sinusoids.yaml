name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
motion:
  sea_state:
    roll_deg: [{amplitude: 0.1, period_s: 10}, {amplitude: 0.1, period_s: 11}, {amplitude: 0.1, period_s: 12}, {amplitude: 0.1, period_s: 13}, {amplitude: 0.1, period_s: 14}, {amplitude: 0.1, period_s: 15}, {amplitude: 0.1, period_s: 16}, {amplitude: 0.1, period_s: 17}, {amplitude: 0.1, period_s: 18}, {amplitude: 0.1, period_s: 19}, {amplitude: 0.1, period_s: 20}, {amplitude: 0.1, period_s: 21}, {amplitude: 0.1, period_s: 22}, {amplitude: 0.1, period_s: 23}, {amplitude: 0.1, period_s: 24}, {amplitude: 0.1, period_s: 25}, {amplitude: 0.1, period_s: 26}, {amplitude: 0.1, period_s: 27}, {amplitude: 0.1, period_s: 28}, {amplitude: 0.1, period_s: 29}]
