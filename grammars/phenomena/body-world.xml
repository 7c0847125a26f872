<!-- Impossible percepts (Manso et al. 2015, section 5): the robot sees a
     person (2) whose torso (3) and head (4) are modelled; the face detector
     has not looked for the nose yet. -->
<AGMModel>
	<symbol id="1" type="robot" />
	<symbol id="2" type="person" />
	<symbol id="3" type="torso" />
	<symbol id="4" type="head" />
	<link src="1" dst="2" label="sees" />
	<link src="3" dst="2" label="partOf" />
	<link src="4" dst="2" label="partOf" />
</AGMModel>
