-- lodcast.tf's helpers, loaded into the lodcast.tf table on first use (by C,
-- in scripts and in TF files alike: it uses only the base, math and table
-- libraries): window/level TFs as radiology viewers have them, CT windows by
-- name, and the named colour maps of colormaps.lua.

return function(tf, colormaps)
  -- Standard CT display windows in HU (level = centre), as radiology viewers
  -- and references list them (e.g. Radiopaedia's "Windowing (CT)").
  tf.windows = {
    brain = {center = 40, width = 80},
    subdural = {center = 75, width = 215},
    stroke = {center = 40, width = 40},
    ["soft-tissue"] = {center = 50, width = 400},
    mediastinum = {center = 50, width = 350},
    liver = {center = 30, width = 150},
    lung = {center = -600, width = 1500},
    bone = {center = 400, width = 1800},
  }

  -- Name -> list of {r, g, b}, first to last (colormaps.lua says where each is from).
  tf.colormaps = colormaps

  local function names_of(t)
    local names = {}
    for name in pairs(t) do names[#names + 1] = name end
    table.sort(names)
    return table.concat(names, ", ")
  end

  -- The colour of map (a list of {r, g, b}) at t in [0, 1], linear between entries.
  local function sample(map, t)
    local x = t * (#map - 1) + 1
    local i = math.min(math.floor(x), #map - 1)
    if #map == 1 then return map[1] end
    local f, a, b = x - i, map[i], map[i + 1]
    return {a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2]), a[3] + f * (b[3] - a[3])}
  end

  local known = {center = true, width = true, window = true, colormap = true, opacity = true, raw = true,
                 samples = true}

  -- tf.window{center =, width = | window = NAME, colormap = "grey", opacity = 1, samples = 32, raw =}:
  -- the window/level of radiology viewers as a TF: over [center - width/2, center + width/2] the colour
  -- runs through the map and the opacity rises linearly from 0 to `opacity` (or from opacity[1] to
  -- opacity[2]); below the window the first, above it the last, are held. Values are in the data's
  -- units unless raw says otherwise, as in every lodcast.tf.
  function tf.window(opts)
    if type(opts) ~= "table" then error("tf.window: expected a table of options, got " .. type(opts), 2) end
    for k in pairs(opts) do
      if not known[k] then error(string.format("tf.window: unknown option '%s' (known: %s)", tostring(k),
                                               names_of(known)), 2) end
    end
    local center, width = opts.center, opts.width
    if opts.window ~= nil then
      local w = tf.windows[opts.window]
      if not w then error(string.format("tf.window: unknown window '%s' (known: %s)", tostring(opts.window),
                                        names_of(tf.windows)), 2) end
      center, width = center or w.center, width or w.width
    end
    if type(center) ~= "number" or type(width) ~= "number" then
      error("tf.window: needs center= and width= (numbers) or window = NAME", 2)
    end
    if not (width > 0 and width < math.huge and center > -math.huge and center < math.huge) then
      error(string.format("tf.window: width must be positive and finite, center finite (got center %g, width %g)",
                          center, width), 2)
    end
    local map = opts.colormap or "grey"
    if type(map) == "string" then
      local found = colormaps[map]
      if not found then error(string.format("tf.window: unknown colormap '%s' (known: %s)", map, names_of(colormaps)), 2) end
      map = found
    elseif type(map) ~= "table" or #map < 1 then
      error("tf.window: colormap must be a name or a list of {r, g, b}", 2)
    end
    local a0, a1 = 0, opts.opacity or 1
    if type(a1) == "table" then a0, a1 = a1[1], a1[2] end
    if type(a0) ~= "number" or type(a1) ~= "number" then
      error("tf.window: opacity must be a number or {lo, hi}", 2)
    end
    local n = opts.samples or 32
    if math.type(n) ~= "integer" or n < 2 or n > 256 then error("tf.window: samples must be an integer 2..256", 2) end
    local points = {raw = opts.raw}
    for k = 0, n - 1 do
      local t = k / (n - 1)
      local c = sample(map, t)
      points[k + 1] = {center - width / 2 + t * width, c[1], c[2], c[3], a0 + t * (a1 - a0)}
    end
    return tf(points)
  end
end
