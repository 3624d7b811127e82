-- The bundled CT abdomen in Hounsfield units for the samples that need HU: its
-- brick file is made next to their output on first use. A sample finds this
-- module beside itself:  package.path = lodcast.files.dirname(arg[0]) .. "/?.lua;" .. package.path

local files = lodcast.files
local here = files.dirname(debug.getinfo(1, "S").source:sub(2))

local abdomen = {input = here .. "/data/ct-abdomen-122x101x112-i32/example_ct.nii.gz"}

-- The volume, preprocessed into OUT_DIR/ct-abdomen.lcv when that is missing.
function abdomen.open(out_dir)
  files.mkdir(out_dir)
  return files.prepped(abdomen.input, out_dir .. "/ct-abdomen.lcv")
end

-- A camera from the front (+y: the NIfTI's world is RAS) with the head up
-- (+z), a little to the patient's left, around the volume's world centre.
function abdomen.front_camera(vol)
  local c = vol.center
  return lodcast.camera{eye = {c[1] - 200, c[2] + 950, c[3] + 120}, target = c, up = {0, 0, 1}, fov = 26}
end

return abdomen
