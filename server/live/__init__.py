"""The live view: a local web page to watch and steer sessions (`hub`: what it shows, `web`: the page,
`folder`: a finished session, run or batch folder served the same way). docs/view.md tells the whole."""
