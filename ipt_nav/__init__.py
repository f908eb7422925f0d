"""ipt_nav: visual navigation by inverse perspective transformation."""
