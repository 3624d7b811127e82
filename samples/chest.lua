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

-- The centre of the volume's box in world (mm).
function chest.centre(vol) return vol.center end

-- Unit world vectors toward the patient's front, left side and head, from the
-- file's anatomical space (the scan's MetaImage is LPS: anterior is -y). A
-- brick file from before orientation was stored (space unknown) is in the
-- scan's voxel order, where +y is the front and -z the head.
function chest.axes(vol)
  if vol.space == "unknown" then return {0, 1, 0}, {1, 0, 0}, {0, 0, -1} end
  local s = vol.space == "RAS" and -1 or 1
  return {0, -s, 0}, {s, 0, 0}, {0, 0, 1}
end

-- From the front, a little to the left and above: eye, target and up.
function chest.front_view(vol)
  local c, front, left, head = vol.center, chest.axes(vol)
  local eye = {}
  for i = 1, 3 do eye[i] = c[i] + 820 * front[i] + 300 * left[i] + 160 * head[i] end
  return eye, c, head
end

return chest
