# ipt_nav train --delta 1 --zones 1,2 --band-percentile 95 --band-method percentile --balanced --zone-split --margin-px 3
# bags: bags/scenario1 bags/scenario2 bags/scenario3 bags/sample
# 106 pairs, 11493 features (3389 obstacle)
/**:
  ros__parameters:
    beta_zone1_mm: 11.648750586518796
    refine_low_mm: 11.648750586518796
    refine_high_mm: 82.68950307174052
    zone1_top_frac: 0.36
