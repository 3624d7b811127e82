-- The bundled CT chest for the samples: preprocessed next to their output on
-- first use, and the front view most of them share. A sample finds this module
-- beside itself:  package.path = lodcast.files.dirname(arg[0]) .. "/?.lua;" .. package.path

local files = lodcast.files
local here = files.dirname(debug.getinfo(1, "S").source:sub(2))

local chest = {input = here .. "/data/ct-chest-256x256x133-u8/LIDC2.mha"}

-- The volume, preprocessed into OUT_DIR/ct-chest.lcv when that is missing.
function chest.open(out_dir)
  files.mkdir(out_dir)
  return files.prepped(chest.input, out_dir .. "/ct-chest.lcv")
end

-- The centre of the volume's box and the volume's world extent in mm.
function chest.centre(vol)
  local centre = {}
  for i = 1, 3 do centre[i] = vol.dims[i] * vol.spacing[i] / 2 end
  return centre
end

-- From the front (+y; the file's direction matrix is not applied, so -z is the
-- head), a little to the side and above: eye and target.
function chest.front_view(vol)
  local c = chest.centre(vol)
  return {c[1] + 300, c[2] + 820, c[3] - 160}, c
end

return chest
