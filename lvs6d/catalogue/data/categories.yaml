# lvs6d category table for scanned objects (Google Scanned Objects, OmniObject3D, plain folders).
#
# Copy this file, edit it and point objects.category_table at the copy: its entries are merged
# over these (a model or a size given there wins; its keywords are tried before these).
#
# models:   exact GSO model folder name -> category.
# keywords: [keyword, category] pairs, tried in order on a model name split into lower-case
#           words at "_", "-", " " and camelCase; a keyword of several words ("utensil_holder")
#           must appear as consecutive words. The first match wins.
# Then a GSO model's own metadata.pbtxt category (e.g. "Shoe" -> shoe) and finally
# "object" name the category.
# sizes_m:  plausible range of the largest bounding-box extent, metres, per category. The
#           procedural categories' ranges are used for names listed nowhere here, and
#           fallback_size_m for the rest. An asset outside its range is skipped ("absurd size");
#           objects.*_unit = auto picks the unit (m, cm, mm) that puts it inside.

fallback_size_m: [0.01, 1.5]

models:
  11pro_SL_TRX_FG: shoe
  BIA_Cordon_Bleu_White_Porcelain_Utensil_Holder_900028: utensil_holder
  Craftsman_Grip_Screwdriver_Phillips_Cushion: screwdriver
  Diamond_Visions_Scissors_Red: scissors
  Kingston_DT4000MR_G2_Management_Ready_USB_64GB: usb_drive
  Magnifying_Glassassrt: magnifying_glass

keywords:
  - [utensil holder, utensil_holder]
  - [magnifying, magnifying_glass]
  - [teapot, teapot]
  - [tea pot, teapot]
  - [mug, mug]
  - [cup, cup]
  - [bowl, bowl]
  - [plate, plate]
  - [saucer, plate]
  - [bottle, bottle]
  - [jar, jar]
  - [vase, vase]
  - [pitcher, pitcher]
  - [kettle, kettle]
  - [pan, pan]
  - [skillet, pan]
  - [pot, pot]
  - [basket, basket]
  - [scissors, scissors]
  - [screwdriver, screwdriver]
  - [hammer, hammer]
  - [wrench, wrench]
  - [pliers, pliers]
  - [knife, knife]
  - [spoon, spoon]
  - [fork, fork]
  - [spatula, spatula]
  - [usb, usb_drive]
  - [mouse, computer_mouse]
  - [keyboard, keyboard]
  - [headphones, headphones]
  - [camera, camera]
  - [phone, phone]
  - [remote, remote_control]
  - [shoe, shoe]
  - [sneaker, shoe]
  - [boot, shoe]
  - [sandal, shoe]
  - [slipper, shoe]
  - [running, shoe]
  - [hat, hat]
  - [cap, hat]
  - [backpack, bag]
  - [bag, bag]
  - [purse, bag]
  - [book, book]
  - [lego, toy]
  - [toy, toy]
  - [dinosaur, toy_figure]
  - [figure, toy_figure]
  - [animal, toy_figure]
  - [doll, toy_figure]
  - [bear, teddy_bear]
  - [ball, ball]
  - [lamp, lamp]
  - [clock, clock]
  - [box, box]
  - [can, can]
  - [cereal, box]
  - [vitamin, medicine_bottle]
  - [pill, medicine_bottle]
  - [soap, soap]
  - [shampoo, bottle]
  - [lotion, bottle]
  - [candle, candle]
  - [tray, tray]
  - [board, board]

sizes_m:
  shoe: [0.08, 0.40]
  utensil_holder: [0.08, 0.30]
  screwdriver: [0.08, 0.45]
  scissors: [0.08, 0.30]
  usb_drive: [0.02, 0.12]
  magnifying_glass: [0.05, 0.35]
  jar: [0.04, 0.30]
  vase: [0.06, 0.60]
  pitcher: [0.10, 0.35]
  kettle: [0.12, 0.40]
  pan: [0.12, 0.60]
  pot: [0.08, 0.50]
  basket: [0.10, 0.60]
  hammer: [0.10, 0.45]
  wrench: [0.08, 0.45]
  pliers: [0.08, 0.35]
  spatula: [0.15, 0.45]
  computer_mouse: [0.06, 0.16]
  headphones: [0.10, 0.30]
  camera: [0.05, 0.30]
  phone: [0.05, 0.20]
  remote_control: [0.08, 0.30]
  hat: [0.15, 0.45]
  bag: [0.15, 0.70]
  book: [0.08, 0.45]
  toy: [0.02, 0.50]
  lamp: [0.10, 0.80]
  candle: [0.03, 0.30]
  tray: [0.15, 0.70]
  board: [0.10, 0.70]
  object: [0.01, 1.5]
