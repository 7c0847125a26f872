<AGMModel>
	<symbol id="1" type="ta" x="100" y="0" />
	<symbol id="5" type="tb" x="500" y="0" />
	<link src="1" dst="5" label="lk" />
</AGMModel>
